# Reference set: the study curated for git (results/reference/NAME/ from the working directory, NAME the results
# folder's name, "default" for the default study). Not part of `all`:
#   snakemake --cores 2 reference --configfile workflow/presets/paper-lowres.yaml
# A study longer than one machine's session: curate what is done with `dustsph reference RESULTS -o SET
# --partial`; on the next machine `dustsph reference --seed SET RESULTS` puts its relaxed gas, reductions and
# per-size summaries back, and the command above runs only the sizes the set lacks.

REFERENCE_NAME = "default" if os.path.basename(RESULTS) == "results" else os.path.basename(RESULTS)
REFERENCE_DIR = f"results/reference/{REFERENCE_NAME}"  # beside the default results, from the working directory


rule reference:
    """dustsph reference: figures redrawn from thinned reductions, the run summaries, the relaxed gas, the
    configuration and the provenance (hashes), at most 30 MB."""
    input:
        reduced=expand(PATHS["reduced"], size=SIZES),
        summary=rules.summarise_runs.output.txt,
        runs=expand(PATHS["run_summary"], size=SIZES),
        relaxed=PATHS["relaxed"],
        study=PATHS["study"],
    output:
        directory(REFERENCE_DIR),
    log:
        log_path("reference"),
    params:
        results=lambda wildcards, input: os.path.dirname(os.path.dirname(input.study)),
        name=REFERENCE_NAME,
        command=lambda wildcards: " ".join(
            ["snakemake --cores 2 reference"]
            + [f"--configfile {os.path.relpath(f, REPO)}" for f in workflow.overwrite_configfiles]
        ),
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    conda:
        ENV
    shell:
        "python -m dustsph.cli reference {params.results:q} -o {output} --reductions {input.reduced} "
        "--name {params.name:q} --command {params.command:q} > {log} 2>&1"
