"""The applications built on the library: the paper's reproduction (`paper`), the studies
(`studies`), parameter sweeps on Dask (`sweeps`), the MeshCat viewer and HTML replays (`viz`),
the benchmarks (`benchmarks`) and the command line (`cli`). The library never imports them."""
