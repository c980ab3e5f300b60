"""usdgaze: emotion-driven eye movement as reproducible USD gaze layers.

Implements Iwao et al., "Analysis and Synthesis of Eye Movement for CG Character by
Considering Emotion and Temporal Coherency": first-order Markov models of saccades,
fixational micro-movement and blinks per emotion, sampled into per-shot gaze curves and
written as USD time samples.
"""

__version__ = "0.9.0"
