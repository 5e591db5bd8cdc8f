# dustsph: a grain-size study of dust in a protoplanetary disc after Barriere-Fouchet et al. (2005).
#
#   setup_gas -> relax_gas (once) -> add_dust -> evolve_dust -> reduce_dust (per grain size) -> plot_figures
#                                                          \-> summarise_runs (all sizes: dustsph summary)
#
# snakemake --cores 2                                   the default study (config.yaml)
# snakemake --configfile workflow/presets/paper-lowres.yaml --workflow-profile workflow/profiles/slurm
# snakemake --report report.html                       figures with captions, the run summary, the configuration
# All physics lives in the dustsph package; the rules only call its command line (workflow/rules/*.smk).

import os


# the default study; `--configfile FILE` overlays it (keys given there win), from any working directory
configfile: os.path.join(workflow.basedir, "config.yaml")


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/gas.smk"
include: "workflow/rules/dust.smk"
include: "workflow/rules/reduce.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/summary.smk"
include: "workflow/rules/reference.smk"


localrules:
    all,
    write_config,


rule all:
    """Every figure, every reduction, the run summary and the resolved configuration of the study."""
    input:
        rules.plot_figures.output,
        expand(PATHS["reduced"], size=SIZES),
        rules.summarise_runs.output,
        PATHS["study"],
    default_target: True
