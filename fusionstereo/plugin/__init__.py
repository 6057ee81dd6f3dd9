"""The plugin kernel: hookspecs, the registry, the plugin base class, parameters, errors."""
