//! Procedural indoor scenes with ground truth, rendered by an independent CPU ray caster.
