$schema: "https://json-schema.org/draft/2020-12/schema"
title: dustsph study configuration
description: >
  One grain-size study after Barriere-Fouchet et al. (2005): set up a gas disc, relax it once, then one
  two-fluid run per grain size, reduce every run to netCDF and draw the figures. Every parameter has a type,
  a unit (in brackets) and a default; unknown keys are errors. Times are code units (a plain number; one
  code unit ~ 159.2 yr) or a number with a unit, 'yr' or 'orbits' (orbits at 100 au, ~1000 yr).
type: object
additionalProperties: false

$defs:
  time:
    description: "a time [code units, or a number with unit 'yr' or 'orbits' (orbits at R = 100 au)]"
    oneOf:
      - type: number
        exclusiveMinimum: 0
      - type: string
        pattern: "^([0-9]+\\.?[0-9]*|\\.[0-9]+)([eE][-+]?[0-9]+)?(yr|orbits?)?$"
  walltime:
    description: "a wall-clock interval: a number > 0 with a unit s, min, h or d (e.g. 30min), or '' for none"
    type: string
    pattern: "^(|([0-9]+\\.?[0-9]*|\\.[0-9]+)(s|min|h|d))$"
  resources:
    type: object
    additionalProperties: false
    properties:
      threads:
        description: "CPU threads of the job; NUMBA_NUM_THREADS follows it (capped by --cores) [-]"
        type: integer
        minimum: 1
        maximum: 1024
        default: 1
      mem_mb:
        description: "memory requested for the job [MB]"
        type: integer
        minimum: 100
        default: 2000
      runtime:
        description: "wall-clock limit requested for the first attempt; attempt n asks for n times this [min]"
        type: integer
        minimum: 1
        default: 60

properties:
  results:
    description: "root folder of all outputs, relative to the working directory [path]"
    type: string
    pattern: "^[A-Za-z0-9_./-]+$"
    default: results

  disc:
    description: "the gas disc (dustsph setup disc; BF05 section 4, PHYSICS.md section 1)"
    type: object
    additionalProperties: false
    default: {}
    # properties: generated from dustsph.setups.disc.Params (dustsph.study.study_schema), defaults from config.yaml
    properties: {}

  relax:
    description: "relaxation of the gas disc alone, done once for all grain sizes (dustsph relax)"
    type: object
    additionalProperties: false
    default: {}
    properties:
      duration:
        $ref: "#/$defs/time"
        description: "relaxation time [code units, yr or orbits at 100 au] (BF05: 8 orbits)"
        default: 8orbits
      dt_out:
        $ref: "#/$defs/time"
        description: "interval between restart snapshots of the relaxation [code units, yr or orbits]"
        default: 1orbit
      checkpoint_every:
        $ref: "#/$defs/walltime"
        description: >
          wall-clock interval of the relaxation's restart checkpoints between its snapshots (dustsph relax
          --checkpoint-every), e.g. 30min or 2h; '' = none (SIGTERM and SIGINT always write one) [s, min, h, d]
        default: ""
      resources:
        $ref: "#/$defs/resources"
        description: "threads, memory [MB] and wall time [min] of the relax_gas job"
        default: {threads: 2, mem_mb: 2000, runtime: 30}

  initial_gas:
    description: >
      a relaxed gas disc to start the dust runs from, in place of setup_gas and relax_gas (rule import_gas:
      dustsph import --gas-only, with disc.zeta, disc.av_beta, disc.av_switch, disc.av_noise and physics applied;
      docs/phantom.md); off by default
    type: object
    additionalProperties: false
    default: {}
    properties:
      file:
        description: >
          a Phantom full dump (gas; the star as a sink, or Phantom's external point mass with `infile`) or a
          dustsph snapshot; its dust is left out; '' = set up and relax the disc of `disc` (default) [path]
        type: string
        default: ""
      infile:
        description: >
          the Phantom .in file of that run: the mass (mass1) and accretion radius (accradius1) of an
          external star (iexternalforce = 1), which dumps do not hold, rkill and the drag; '' = none [path]
        type: string
        default: ""

  dust:
    description: "the dust runs, one per grain size (dustsph add-dust, dustsph run)"
    type: object
    additionalProperties: false
    default: {}
    properties:
      sizes:
        description: >
          grain radii as labels with a unit [nm, um, mm, cm, m or km], e.g. 1um, 100um, 1mm, 10cm, 1m, 10m;
          one run per label (BF05 low resolution: 1um ... 10m)
        type: array
        minItems: 1
        uniqueItems: true
        items:
          type: string
          description: "a grain radius: a positive number followed by a unit nm, um, mm, cm, m or km [length]"
          pattern: "^([0-9]+\\.?[0-9]*|\\.[0-9]+)(nm|um|mm|cm|m|km)$"
        default: [1um, 10um, 100um, 1mm, 1cm, 10cm, 1m, 10m]
      dust_fraction:
        description: "dust mass / total (gas + dust) mass at injection [-] (BF05: 0.01)"
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.01
      grain_density_gcc:
        description: "intrinsic grain density rho_int [g/cm^3] (BF05: 1)"
        type: number
        exclusiveMinimum: 0
        maximum: 100
        default: 1.0
      duration:
        $ref: "#/$defs/time"
        description: "evolution after dust injection [code units, yr or orbits at 100 au] (BF05: 8 orbits)"
        default: 8orbits
      dt_out:
        $ref: "#/$defs/time"
        description: >
          interval between snapshots of a dust run [code units, yr or orbits]; every snapshot is reduced
          (Fig. 5 draws them all, Fig. 6 wants one at 400 yr after injection)
        default: 200yr
      drag:
        description: "drag integration scheme [implicit or explicit] (BF05: implicit, their appendix A)"
        type: string
        enum: [implicit, explicit]
        default: implicit
      backreaction:
        description: "drag of the dust on the gas [true/false] (BF05: false)"
        type: boolean
        default: false
      checkpoint_every:
        $ref: "#/$defs/walltime"
        description: >
          wall-clock interval of each dust run's restart checkpoints between its snapshots (dustsph run
          --checkpoint-every), for queues that kill without warning, e.g. 30min; '' = none (SIGTERM and
          SIGINT always write one) [s, min, h, d]
        default: ""
      resources:
        $ref: "#/$defs/resources"
        description: "threads, memory [MB] and wall time [min] of each evolve_dust job"
        default: {threads: 1, mem_mb: 2000, runtime: 60}

  physics:
    description: >
      extra physics parameters passed to every simulation as `--set key=value` (see `dustsph params`;
      e.g. drag_kernel, hfact, courant, drag_max_substeps), with the units listed there
    type: object
    additionalProperties: false
    default: {}
    # properties: generated from dustsph.config.Physics (dustsph.study.study_schema), no defaults
    properties: {}

  reduce:
    description: "the grids of `dustsph reduce` (azimuthal averages, slices, profiles)"
    type: object
    additionalProperties: false
    default: {}
    # properties: generated from dustsph.analysis.grid.GridSpec (dustsph.study.study_schema), defaults from
    # config.yaml, and these:
    properties:
      resources:
        $ref: "#/$defs/resources"
        description: "threads, memory [MB] and wall time [min] of each reduce_dust job"
        default: {threads: 1, mem_mb: 2000, runtime: 30}
