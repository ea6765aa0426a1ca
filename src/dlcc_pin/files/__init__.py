"""What is read and written: case files, result folders, study tables."""
