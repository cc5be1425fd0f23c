"""The method x seed benchmark: resumable cells and the report they feed."""
