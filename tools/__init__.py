"""Ground tools: step grading, the paper's tables, and (later) the step commander and tuner."""
