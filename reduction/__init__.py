"""Modal reduction (see the reduction issue); empty for now."""
