"""Reading and writing fragdem data files."""
