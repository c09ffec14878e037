"""The simulation layer: truth plant, DoS attack, closed-loop simulator, batch engine, worst-case adversary, baseline MPC and the closed-loop runner."""
