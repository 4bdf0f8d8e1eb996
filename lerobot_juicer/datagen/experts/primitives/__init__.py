"""6-DoF data-generation primitives: part meshes and grasp sampling, placement from the task's
assembled poses, OMPL joint-space planning with MuJoCo collision checks, and Cartesian/articulated
motions through IK. Each module holds one concept; experts compose them."""
