"""The paper's Section V scenario: a unicycle in an 8 x 5 maze with static and moving obstacles."""
