import gymnasium as gym
import symrl

# Gymnasium's CartPole-v1: the mirror negates x, x_dot, theta, theta_dot and swaps the pushes.
mirror = symrl.Symmetry("Mirror", observation=([0, 1, 2, 3], [-1, -1, -1, -1]), action=[1, 0])
symrl.check_symmetry(gym.make("CartPole-v1"), mirror)  # raises if the table is wrong
agent = symrl.Agent("CartPole-v1", mirror, "ensemble", total_steps=150_000, seed=1)
agent.train()
agent.save("runs/cartpole-py")
print(f"mean_return: {agent.evaluate(episodes=20)['mean_return']}")
