"""The flexible-body file (HDF5, :mod:`formats.body_file`, specified in
``docs/flexible-body-format.md``) and its exporters (:mod:`formats.paraview`; Exudyn, SID and MBDyn
to come). The multibody solver reads bodies through this package only."""
