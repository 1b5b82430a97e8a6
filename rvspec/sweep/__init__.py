"""Running many: scenario sweeps over seeds and settings (`runner`) and the executor they and
sliced checks share, a process pool or a Dask cluster (`parallel`)."""
