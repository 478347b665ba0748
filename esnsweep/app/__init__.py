"""The Hydra adapter, above the runtime: the Hydra application (:mod:`.hydra_app`: task
function, early checks, error lines), the batched multirun sweeper (:mod:`.sweeper`, which
Hydra reaches through ``hydra_plugins/esnsweep_sweeper/``) with its launchers and a local Ray
cluster kept on loopback (:mod:`.ray_local`), and the resolvers the config names
(:mod:`.resolvers`). Nothing below this package imports Hydra's application machinery."""
