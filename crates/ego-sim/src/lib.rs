//! CPU simulator: scenes, renderer, G1-like body with collisions, the paper's task families and the oracle expert.
