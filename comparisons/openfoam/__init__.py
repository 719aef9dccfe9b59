"""The VOF counterpart: OpenFOAM interFoam cases generated from the shared case file.

- :mod:`.runner` -- ``run_case`` (what ``slosh run CASE --method vof`` calls);
- :mod:`.writer` -- the case directory; :mod:`.mesh` -- ``blockMesh`` and baffles;
  :mod:`.motion` -- ``dynamicMeshDict``; :mod:`.dictionaries` -- fields, properties,
  controls; :mod:`.sampling` -- probe / gauge placement and reading the samples;
- :mod:`.foamdict` -- safe dictionary writing; :mod:`.tools` -- running OpenFOAM;
  :mod:`.logs` -- solver-log statistics; :mod:`.checks` -- mesh and motion checks.
"""
