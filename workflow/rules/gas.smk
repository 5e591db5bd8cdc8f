# Gas stage: set up the disc, relax it ONCE (8 orbits in BF05); every grain size starts from the relaxed gas.
# With `initial_gas.file` set, import_gas makes the relaxed gas from that file instead (a disc relaxed with
# Phantom, or a dustsph snapshot), and setup_gas and relax_gas do not run.


rule setup_gas:
    """Gas disc initial conditions (dustsph setup disc)."""
    output:
        PATHS["gas_ic"],
    log:
        log_path("setup_gas"),
    params:
        disc=lambda wildcards: set_args(config["disc"]),
        physics=lambda wildcards: set_args(config["physics"]),
        prov=provenance_arg("gas", "setup_gas"),
        stamp=PROVENANCE_SCRIPT,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        ENV
    shell:
        "export NUMBA_NUM_THREADS={threads} OMP_NUM_THREADS=1; "
        "python -m dustsph.cli setup disc {params.disc} {params.physics} --force -o {output} > {log} 2>&1 && "
        "python {params.stamp} stamp {output} --info {params.prov:q} >> {log} 2>&1"


rule relax_gas:
    """Evolve the gas alone, resumably: the restart snapshots go to an undeclared run directory."""
    input:
        rules.setup_gas.output,
    output:
        PATHS["relaxed"],
    log:
        log_path("relax_gas"),
    benchmark:
        f"{RESULTS}/gas/relax_gas.benchmark.tsv"
    params:
        rundir=RELAX_RUNDIR,
        duration=config["relax"]["duration"],
        dt_out=config["relax"]["dt_out"],
        prov=provenance_arg("relax", "relax_gas"),
        stamp=PROVENANCE_SCRIPT,
    threads: config["relax"]["resources"]["threads"]
    resources:
        mem_mb=res("relax", "mem_mb"),
        runtime=lambda wildcards, attempt: res("relax", "runtime", attempt),
        checkpoint=checkpoint_arg("relax"),  # a resource: how the run is executed, no rerun trigger (common.smk)
    conda:
        ENV
    shell:
        # on SIGTERM the shell waits for dustsph's restart file and exit code 75 (dust.smk, evolve_dust)
        "trap true TERM; export NUMBA_NUM_THREADS={threads} OMP_NUM_THREADS=1; "
        "python -m dustsph.cli relax {input} --duration {params.duration} --dt-out {params.dt_out} "
        "--rundir {params.rundir} {resources.checkpoint} -o {output} >> {log} 2>&1 && "
        "python {params.stamp} stamp {output} --info {params.prov:q} >> {log} 2>&1"


if config["initial_gas"]["file"]:

    ruleorder: import_gas > relax_gas

    rule import_gas:
        """The relaxed gas from `initial_gas.file` (dustsph import --gas-only), in place of setup_gas and
        relax_gas: a Phantom dump in dustsph code units, or a dustsph snapshot, without its dust."""
        input:
            dump=config["initial_gas"]["file"],
            infile=[config["initial_gas"]["infile"]] if config["initial_gas"]["infile"] else [],
        output:
            PATHS["relaxed"],
        log:
            log_path("import_gas"),
        params:
            infile=lambda wildcards, input: f"--infile {input.infile[0]}" if input.infile else "",
            settings=lambda wildcards: set_args(
                {k: config["disc"][k] for k in ("zeta", "av_beta", "av_switch", "av_noise")} | config["physics"]),
            prov=provenance_arg("relax", "import_gas"),
            stamp=PROVENANCE_SCRIPT,
        threads: 1
        resources:
            mem_mb=2000,
            runtime=10,
        conda:
            ENV
        shell:
            "python -m dustsph.cli import {input.dump} {params.infile} --gas-only {params.settings} --force "
            "-o {output} > {log} 2>&1 && "
            "python {params.stamp} stamp {output} --info {params.prov:q} >> {log} 2>&1"
