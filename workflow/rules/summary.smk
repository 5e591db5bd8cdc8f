# Run summary: one row per grain size (dustsph summary), in the report beside the figures.


rule summarise_run:
    """dustsph summary of one grain size at the end of its run (JSON), written beside its reduction: the table
    of all sizes merges these, so it needs no run's snapshots (a study completed on several machines)."""
    input:
        rules.evolve_dust.output.snapshots,
    output:
        PATHS["run_summary"],
    log:
        log_path("summarise_run", per_size=True),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=15,
    conda:
        ENV
    shell:
        "export NUMBA_NUM_THREADS={threads} OMP_NUM_THREADS=1; "
        "python -m dustsph.cli summary {input} --json -o {output} > {log} 2>&1"


rule summarise_runs:
    """dustsph summary of every grain size at the end of its run: Stokes number range, radius of mu = 1, mass
    accreted, particles escaped, h/H where the gas is unresolved, alpha_SS, and the flags of runs to check."""
    input:
        expand(PATHS["run_summary"], size=SIZES),
    output:
        txt=report(PATHS["summary_txt"], caption="../report/run_summary.rst", category="Run summary",
                   labels={"format": "table"}),
        json=report(PATHS["summary_json"], category="Run summary", labels={"format": "JSON"}),
        provenance=f"{PATHS['summary']}/provenance.json",
    log:
        log_path("summarise_runs"),
    params:
        prov=provenance_arg("summary", "summarise_runs"),
        stamp=PROVENANCE_SCRIPT,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=15,
    conda:
        ENV
    shell:
        "python -m dustsph.cli summary {input} -o {output.txt} --json-output {output.json} > {log} 2>&1 && "
        "python {params.stamp} stamp {output} --info {params.prov:q} "
        "--sidecar {output.provenance} >> {log} 2>&1"
