# No detection: an empty object map (mapping-only runs, registration sweeps).
name: none
