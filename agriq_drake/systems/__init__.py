"""Drake LeafSystems of the controller: thin wrappers over the kinematics and planning layers."""
