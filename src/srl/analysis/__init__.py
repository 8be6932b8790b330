"""Results from run directories: which runs there are (``runs``), and the paper's tables of them (``table``)."""
