"""Studies: grids of runs that answer a question the paper leaves open, each a table
(Markdown + JSON) and figures; built on the library like the paper's reproduction. The
predictors under noise (`predictors`), a dynamic arm (`dynamics`), and every controller on
random scenes (`scenes`, `amsip-pin bench-scenes`)."""
