# Local runs (used automatically: Snakemake loads workflow/profiles/default unless --workflow-profile says
# otherwise). `snakemake --cores 2` runs the default study.
cores: 2
printshellcmds: true
rerun-incomplete: true        # a killed dust run resumes from its last snapshot (run directory kept)
show-failed-logs: true
latency-wait: 5
default-resources:
  mem_mb: 2000
  runtime: 60
