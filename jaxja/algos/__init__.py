"""The learners: the `Learner` interface (`learner`), recurrent PPO (`ppo`) and MADDPG
(`maddpg`) with the method table above them (`methods.make_learner`), GAE, the replay buffer,
greedy evaluation, the traced settings (`hparams`), frozen experts as data (`experts`) and one
seed's envs over several devices (`env_split`). Nothing here reads or writes a directory."""
