# Scene change detection: map `scene`, then `scene_after` (default `next`: a twin's next variant), and report the
# objects added and removed between them (object_map_with_states results, scored with SCD OMQ).
#   semmap run task=scd scene=miniroom_1 scene_after=miniroom_2
# How the two object maps are compared: task.changes.* (semmap.changes.ChangeConfig).
name: scd
