"""Kinematics (paper §3.2): the pose equations of Eq. 7 (:mod:`.pose_model`), solved one
time after another by continuation (:mod:`.kinematics`, :mod:`.simulate`) or for every
sampled time at once (:mod:`.batch_poses`)."""
