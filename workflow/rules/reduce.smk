# Reduce stage: every snapshot of a run to azimuthal averages, slices and profiles in one netCDF file.


rule reduce_dust:
    """dustsph reduce: SPH kernel interpolation onto grids, physical units, CF attributes."""
    input:
        snapshots=rules.evolve_dust.output.snapshots,
    output:
        PATHS["reduced"],
    log:
        log_path("reduce_dust", per_size=True),
    params:
        grid=reduce_args(config),
        prov=provenance_arg("reduce", "reduce_dust"),
        stamp=PROVENANCE_SCRIPT,
    threads: config["reduce"]["resources"]["threads"]
    resources:
        mem_mb=res("reduce", "mem_mb"),
        runtime=lambda wildcards, attempt: res("reduce", "runtime", attempt),
    conda:
        ENV
    shell:
        "export NUMBA_NUM_THREADS={threads} OMP_NUM_THREADS=1; "
        "python -m dustsph.cli reduce {input.snapshots} -o {output} {params.grid} > {log} 2>&1 && "
        "python {params.stamp} stamp {output} --info {params.prov:q} >> {log} 2>&1"
