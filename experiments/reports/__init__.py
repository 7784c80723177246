"""What a run or a sweep leaves for people to read: the run figure, the summary
recomputed from a log, a sweep's printed summary and figures, and plans side by side."""
