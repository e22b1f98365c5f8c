"""The kiel_drake Drake model package (package.xml), importable so that it ships in the wheel."""
