"""The command line: ``mh370nlp COMMAND``, one thin module per command over the Python API."""
