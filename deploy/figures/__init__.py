"""`tidemark figures`: the paper's Figs. 3–11 and a table of metrics, from seeded in-process runs.

A functional core computes every series and number from the runs (`signals`, `views`,
`compare`, `tables`); thin matplotlib shells draw them (`plot_sensor`, `plot_paths`); `command`
is the subcommand. docs/figures.md says what each figure shows and the decisions behind it.
"""
