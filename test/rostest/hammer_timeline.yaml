# The hammer rostest's timeline (test/rostest/node_hammer.test): a still camera, no disturbance and no
# blackout, so every gap in the tf is the node's.
version: 1
events: []
