hydra:
  run:
    dir: ${esnsweep_results_dir:}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  launcher:
    _target_: hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher
    ray:
      init:
        address: auto
      remote: {}
  sweeper:
    _target_: hydra_plugins.esnsweep_sweeper.esnsweep_sweeper.EsnsweepSweeper
    shards: 2
    params: null
  help:
    app_name: esnsweep
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: ${esnsweep_help:}
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
      plain:
        format: '%(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: plain
        stream: ext://sys.stdout
      file:
        class: logging.FileHandler
        formatter: simple
        filename: ${hydra.runtime.output_dir}/.hydra/${hydra.job.name}.log
        delay: true
    root:
      level: WARNING
      handlers:
      - console
      - file
    disable_existing_loggers: false
    loggers:
      esnsweep:
        level: INFO
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks:
    esnsweep_checks:
      _target_: esnsweep.app.Checks
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra/launcher=ray
    - hydra.launcher.ray.init.address=auto
    - hydra.sweeper.shards=2
    - hydra.mode=MULTIRUN
    task:
    - esn.washout=20
    - esn.sampling=200
    - esn.test=60
    - task.samples_per_loop=20
    - progress=False
    - report=False
    - workers=1
    - grid.spectral_radius=[0.5,0.7,0.9]
    - grid.feedback_range=[1e-15,0.05,1.0]
    - grid.n_units=[8,16]
    - grid.replicates=4
    - chunk_size=6
    - output_dir=out
    - shard=1/2
  job:
    name: esnsweep
    chdir: false
    override_dirname: chunk_size=6,esn.sampling=200,esn.test=60,esn.washout=20,grid.feedback_range=[1e-15,0.05,1.0],grid.n_units=[8,16],grid.replicates=4,grid.spectral_radius=[0.5,0.7,0.9],output_dir=out,progress=False,report=False,shard=1/2,task.samples_per_loop=20,workers=1
    id: job_id_for_1
    num: 1
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /tmp/pytest-of-root/pytest-13/test_ray_cluster_two_shards_eq0
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/main/configs
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: /work/main/multirun/2026-12-16/14-11-39/1
    choices:
      sweep: demo
      task: motor_primitives
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: esnsweep
      hydra/launcher: ray
      hydra/output: default
  verbose: false
