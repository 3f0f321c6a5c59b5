"""A plugin module whose import raises (tests/test_plugin_faults.py)."""

raise RuntimeError("this plugin cannot be imported")
