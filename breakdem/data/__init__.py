"""Package data: the paper's tables as CSV, each row with its source."""
