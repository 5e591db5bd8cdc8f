# SLURM: every grain size runs as its own job.
#   snakemake --workflow-profile workflow/profiles/slurm [--configfile workflow/presets/paper-lowres.yaml]
# Add your site's account / partition, e.g. on the command line
#   --default-resources slurm_account=myproj slurm_partition=compute
# or below under default-resources. Threads, memory and runtime of the simulation rules come from the config
# (relax.resources, dust.resources, reduce.resources; presets scale them); the runtime of attempt n is n times
# the configured one, so a run stopped by the time limit is resubmitted with more time and resumes from its
# restart file or last snapshot (rerun-incomplete).
executor: slurm
jobs: 100
retries: 2
rerun-incomplete: true
keep-going: true
printshellcmds: true
show-failed-logs: true
latency-wait: 60
max-status-checks-per-second: 1
default-resources:
  mem_mb: 2000
  runtime: 60
# the light rules (the simulation rules take theirs from the config)
set-resources:
  # SIGTERM 5 min before the time limit (SLURM's own SIGTERM at the limit leaves only KillWait, often 30 s,
  # before SIGKILL): the run stops at the end of its step, writes its restart file and exits with 75; the
  # retry (attempt n asks for n times the runtime) resumes from it
  relax_gas:
    slurm_extra: "'--signal=TERM@300'"
  evolve_dust:
    slurm_extra: "'--signal=TERM@300'"
  setup_gas:
    mem_mb: 2000
    runtime: 15
  add_dust:
    mem_mb: 2000
    runtime: 15
  plot_figures:
    mem_mb: 4000
    runtime: 30
  summarise_run:
    mem_mb: 2000
    runtime: 15
  summarise_runs:
    mem_mb: 2000
    runtime: 15
set-threads:
  setup_gas: 1
  add_dust: 1
  plot_figures: 1
  summarise_run: 1
  summarise_runs: 1
