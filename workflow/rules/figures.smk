# Figures: BF05 Figs. 1-6 and Fig. 7 from the reductions of all grain sizes; the study's resolved config.


rule plot_figures:
    """dustsph plot: PNG + PDF of every figure, captioned in the Snakemake report."""
    input:
        expand(PATHS["reduced"], size=SIZES),
    output:
        **{f"{fig}_png": report(f"{PATHS['figures']}/{fig}.png", caption=f"../report/{fig}.rst",
                                category="Figures", labels={"figure": fig.split("_")[0], "format": "PNG"})
           for fig in FIGURES},
        **{f"{fig}_pdf": f"{PATHS['figures']}/{fig}.pdf" for fig in FIGURES},
        provenance=f"{PATHS['figures']}/provenance.json",
    log:
        log_path("plot_figures"),
    params:
        outdir=lambda wildcards, output: os.path.dirname(output.provenance),
        prov=provenance_arg("figures", "plot_figures"),
        stamp=PROVENANCE_SCRIPT,
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    conda:
        ENV
    shell:
        "python -m dustsph.cli plot {input} --outdir {params.outdir} > {log} 2>&1 && "
        "python {params.stamp} stamp {output} --info {params.prov:q} "
        "--sidecar {output.provenance} >> {log} 2>&1"


rule write_config:
    """The study's resolved configuration (defaults filled in) with the versions that ran it."""
    output:
        report(PATHS["study"], caption="../report/config.rst", category="Configuration"),
    log:
        log_path("write_config"),
    params:
        prov=lambda wildcards: json.dumps({"rule": "write_config", "config": config}, sort_keys=True),
        stamp=PROVENANCE_SCRIPT,
    resources:
        mem_mb=500,
        runtime=5,
    conda:
        ENV
    shell:
        "python {params.stamp} config --info {params.prov:q} -o {output} > {log} 2>&1"
