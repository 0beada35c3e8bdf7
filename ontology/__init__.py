"""The household ontology (``household.ttl``), installed as the data package
``kb_expect.ontology_files``; :mod:`kb_expect.ontology.hierarchy` loads it."""
