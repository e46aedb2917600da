"""The paper's studies, one module per figure; each ``run(out)`` writes its
tables, plots and a results.json into ``out`` and returns the summary."""
