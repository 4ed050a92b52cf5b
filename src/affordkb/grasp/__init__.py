"""Grasp synthesis: the Panda hand model, antipodal candidates, stability and collision scores, planning."""
