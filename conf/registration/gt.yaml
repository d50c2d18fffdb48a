# Ground-truth poses: the ceiling for mapping and detection.
method: gt
