"""The test suite as a package, so that pytest does not put ``tests/`` itself on
``sys.path``: its folder ``ray/`` would otherwise shadow the ``ray`` package."""
