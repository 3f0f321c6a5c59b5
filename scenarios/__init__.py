"""The bundled scenario files (a data package: ``importlib.resources.files("statetime.scenarios")``)."""
