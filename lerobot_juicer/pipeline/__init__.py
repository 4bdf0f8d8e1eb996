"""The end-to-end JUICER loop (`juicer-pipeline`) and its report."""
