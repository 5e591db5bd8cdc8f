# Dust stage, one job per grain size: add dust on top of the relaxed gas, evolve (resumable).


rule add_dust:
    """Dust particles on top of the relaxed gas particles, same positions and velocities (BF05 section 4)."""
    input:
        PATHS["relaxed"],  # made by relax_gas, or by import_gas when initial_gas.file is set (gas.smk)
    output:
        PATHS["dust_ic"],
    log:
        log_path("add_dust", per_size=True),
    params:
        dust_fraction=config["dust"]["dust_fraction"],
        grain_density=config["dust"]["grain_density_gcc"],
        prov=provenance_arg("dust", "add_dust"),
        stamp=PROVENANCE_SCRIPT,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        ENV
    shell:
        "python -m dustsph.cli add-dust {input} --grain-size {wildcards.size} "
        "--dust-fraction {params.dust_fraction} --grain-density {params.grain_density} "
        "-o {output} > {log} 2>&1 && "
        "python {params.stamp} stamp {output} --info {params.prov:q} >> {log} 2>&1"


rule evolve_dust:
    """Two-fluid run of one grain size. The snapshots go to an undeclared run directory, from which a killed
    or timed-out job resumes (--rerun-incomplete, SLURM retries; on SIGTERM the run writes a restart file
    first and exits with code 75); at the end they are published (hard links) into the declared snapshot
    folder and the final state is copied to final.h5."""
    input:
        rules.add_dust.output,
    output:
        final=PATHS["final"],
        snapshots=directory(PATHS["snapshots"]),
    log:
        log_path("evolve_dust", per_size=True),
    benchmark:
        f"{RESULTS}/dust/{{size}}/evolve_dust.benchmark.tsv"
    params:
        rundir=dust_rundir,
        duration=config["dust"]["duration"],
        dt_out=config["dust"]["dt_out"],
        drag=config["dust"]["drag"],
        backreaction="on" if config["dust"]["backreaction"] else "off",
        physics=lambda wildcards: set_args(config["physics"]),
        prov=provenance_arg("dust", "evolve_dust"),
        stamp=PROVENANCE_SCRIPT,
    threads: config["dust"]["resources"]["threads"]
    resources:
        mem_mb=res("dust", "mem_mb"),
        runtime=lambda wildcards, attempt: res("dust", "runtime", attempt),
        checkpoint=checkpoint_arg("dust"),  # a resource: how the run is executed, no rerun trigger (common.smk)
    conda:
        ENV
    shell:
        # `trap true TERM`: on SIGTERM (a SLURM time limit signals the whole job step) the shell waits for
        # dustsph to write its restart file and passes on its exit code 75 instead of dying first
        "trap true TERM; export NUMBA_NUM_THREADS={threads} OMP_NUM_THREADS=1; "
        "final=$(python -m dustsph.cli run {input} --duration {params.duration} --dt-out {params.dt_out} "
        "--drag {params.drag} --backreaction {params.backreaction} {params.physics} {resources.checkpoint} "
        "-o {params.rundir} 2>> {log}) && "
        "python {params.stamp} publish {params.rundir} --final-snapshot $final --final {output.final} "
        "--snapshots {output.snapshots} --info {params.prov:q} >> {log} 2>&1"
