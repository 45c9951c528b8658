"""Residual rotation correction: the paper's T_i @ Rot_z(K_p (alpha_t - alpha))."""
