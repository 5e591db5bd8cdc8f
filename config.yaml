# The default dustsph study: BF05's eight grain sizes on a disc that is resolved (h < H) outside ~70 au, at a
# scale a 2-core machine finishes within 20 minutes (`snakemake --cores 2`; measured time in README.md).
# Compared with BF05 (workflow/presets/paper-lowres.yaml) it has 15 000 gas particles instead of ~25 000 and an
# inner radius of 30 au instead of 0.5 au (the innermost orbits set the cost, and every particle lies where the
# figures look), BF05's 8 orbits (at 100 au) of gas relaxation, then 6 orbits with dust instead of 8.
# Every key, its unit, range and default: workflow/schemas/config.schema.yaml. Unknown keys are errors.

results: results

disc:
  N_gas: 15000           # gas particles (BF05 low resolution: ~25 000)
  M_gas: 0.0099          # M_sun
  R_in_au: 30.0          # au (BF05: 0.5)
  R_out_au: 300.0        # au
  p: 1.5                 # Sigma ~ R^-p
  q: 0.375               # c_s ~ R^-q
  H_over_R: 0.1          # at R0_au (not in BF05; 0.1 makes their low resolution unresolved only inside
                         # 20-40 au, as they say: PHYSICS.md section 1); 0.05 is the thinner alternative
  R0_au: 100.0           # au
  r_acc_au: 24.0         # au, accretion radius (BF05: 0.4 for R_in = 0.5)
  zeta: 0.1              # artificial viscosity (BF05's Murray term, all pairs)
  av_beta: 0.0           # quadratic viscosity on approaching pairs (BF05: 0)
  av_switch: balsara     # the beta term's switch: balsara, none or reconstructed
  av_noise: 5.0          # linear viscosity on the particle noise, not on the shear (BF05: 0)
  pressure_corrected: false
  seed: 42
  placement: quasi-random   # quasi-random or random
  H_code: H              # vertical start: H (hydrostatic) or max (BF05: max(H, h))

relax:
  duration: 8orbits      # BF05: 8 orbits at 100 au (~8000 yr)
  dt_out: 1orbit         # restart snapshots of the relaxation
  resources: {threads: 2, mem_mb: 2000, runtime: 30}   # runtime in minutes

dust:
  sizes: [1um, 10um, 100um, 1mm, 1cm, 10cm, 1m, 10m]
  dust_fraction: 0.01    # dust / total mass (BF05: 1 %)
  grain_density_gcc: 1.0 # g/cm^3
  duration: 6orbits      # after injection (BF05: 8 orbits; 6 keep the study within 20 min on 2 cores)
  dt_out: 400yr          # every snapshot is reduced (Fig. 5: all times; Fig. 6: 400 yr after injection)
  drag: implicit
  backreaction: false
  resources: {threads: 1, mem_mb: 2000, runtime: 60}   # two runs side by side on 2 cores

physics: {}              # extra `dustsph run --set key=value` physics parameters (see `dustsph params`)

reduce:
  nR: 48
  nz: 40
  nxy: 96
  profile_radius_au: 150.0
  resources: {threads: 1, mem_mb: 2000, runtime: 30}
