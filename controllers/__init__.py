"""Built-in controllers, registered by name in ``ssmr_mj.run.registry``."""
