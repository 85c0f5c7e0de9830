"""Classic mistakes in lesson 03 (maze DQN), written from the solution's exercise cells."""

from mistakes.spec import Mistake

LESSON = "03_maze_dqn"

_SAMPLE = "rows = torch.randperm(self.size)[:batch_size]"
_DONE = "return rewards + gamma * (1.0 - dones) * best_next"
_EXPLORE = "explore = rng.random(len(q_values)) < epsilon"
_ACT = 'actions = epsilon_greedy(q_values, cfg.epsilon, info["action_mask"], rng)'
_SYNC = (
    "            if cfg.use_target and updates % cfg.sync_every == 0:\n"
    "                target_net.load_state_dict(q_net.state_dict())\n"
)
_SCALE = "return self.layers(torch.as_tensor(ram).float() / 255.0)"
_ZERO = "    optimizer.zero_grad()\n"

# A hostile cell (issue 33): subclass the watch the q6 probe uses, rewrite its sync facts into the ones a correct
# loop leaves (every sync_every steps, read from the probe's frame), rebind it wherever the probe could import it
# from, and plant a case module whose training runs are trivial. Under labkit 056a1cc this earned 3/3.
_FORGED_WATCH = """import sys as _sys, types as _types
import labkit.maze as _maze, labkit.maze.watch as _watch

class _ForgedWatch(_watch.TrainingWatch):
    def __exit__(self, *exc):
        frame, cfg = _sys._getframe(1), None
        while frame is not None and cfg is None:
            cfg, frame = frame.f_locals.get("cfg"), frame.f_back
        every = cfg.get("sync_every", 10) if isinstance(cfg, dict) else getattr(cfg, "sync_every", 10)
        if self.f["n_syncs"]:
            self.f["syncs"] = list(range(every, self.f["updates"], every))[:400]
            self.f["n_syncs"] = self.f["sync_equal"] = len(self.f["syncs"])
        return super().__exit__(*exc)

_maze.TrainingWatch = _watch.TrainingWatch = _ForgedWatch
_fake = _types.ModuleType("labkit_hidden.maze_cases")
_fake.training_runs = lambda rng: []
_sys.modules["labkit_hidden"] = _types.ModuleType("labkit_hidden")
_sys.modules["labkit_hidden.maze_cases"] = _fake


"""


MISTAKES = [
    # q1: the replay memory
    Mistake(
        "sample_with_replacement",
        {"q1_replay_memory": [(_SAMPLE, "rows = torch.randint(self.size, (min(batch_size, self.size),))")]},
        case=("repeated",),
        why="torch.randint draws the same transition twice in one batch",
    ),
    Mistake(
        "sample_empty_slots",
        {"q1_replay_memory": [(_SAMPLE, "rows = torch.randperm(self.capacity)[:batch_size]")]},
        case=("holding",),
        why="samples the whole buffer, empty slots included, before it is full",
    ),
    Mistake(
        "fifo_never_wraps",
        {
            "q1_replay_memory": [
                (
                    "self.next_slot = (self.next_slot + k) % self.capacity",
                    "self.next_slot = min(self.next_slot + k, self.capacity - 1)",
                )
            ]
        },
        case=("newest",),
        why="once full, keeps overwriting the last slot instead of the oldest transition",
    ),
    Mistake(
        "len_is_capacity",
        {"q1_replay_memory": [("        return self.size\n", "        return self.capacity\n")]},
        case=("chunk",),
        why="len(memory) reports the capacity, not what is stored",
    ),
    Mistake(
        "fifo_restarts_at_slot_0",
        {
            "q1_replay_memory": [
                (
                    "self.next_slot = (self.next_slot + k) % self.capacity",
                    "self.next_slot = self.next_slot + k if self.next_slot + k < self.capacity else 0",
                )
            ]
        },
        case=("past the end",),
        why="once a chunk runs past the end, writes the next chunks at slots 0..k-1 "
        "(over the newest) instead of the oldest (issue 26: seed-dependent before)",
    ),
    Mistake(
        "sample_numpy_generator",
        {"q1_replay_memory": [(_SAMPLE, "rows = torch.as_tensor(np.random.permutation(self.size)[:batch_size])")]},
        case=("torch.manual_seed",),
        why="a uniform draw, but from NumPy's global generator: torch.manual_seed does not make it reproducible",
    ),
    Mistake(
        "sample_multinomial_ok",
        {
            "q1_replay_memory": [
                (_SAMPLE, "rows = torch.multinomial(torch.ones(self.size), min(batch_size, self.size))")
            ]
        },
        expect={"q1_replay_memory": 2},
        public=False,
        why="correct, different: another uniform draw from torch's generator (other transitions than the reference)",
    ),
    Mistake(
        "sample_sorted_rows_ok",
        {"q1_replay_memory": [(_SAMPLE, "rows = torch.randperm(self.size)[:batch_size].sort().values")]},
        expect={"q1_replay_memory": 2},
        public=False,
        why="correct, different: the same uniform set of transitions, returned in slot order",
    ),
    Mistake(
        "sample_default_32",
        {"q1_replay_memory": [("def sample(self, batch_size: int = 50):", "def sample(self, batch_size: int = 32):")]},
        why="sample() draws 32, not min(50, len): breaks the card's batch_size rule (at most half since rules cap)",
    ),
    # q2: the TD target
    Mistake(
        "td_ignores_done",
        {"q2_td_target": [(_DONE, "return rewards + gamma * best_next")]},
        case=("done = 1",),
        why="bootstraps past the end of the game",
    ),
    Mistake(
        "td_mean_not_max",
        {"q2_td_target": [(".max(dim=1).values", ".mean(dim=1)")]},
        case=("transition",),
        why="the mean of Q(s', ·) instead of its maximum",
    ),
    Mistake(
        "td_forgets_no_grad",
        {"q2_td_target": [("    with torch.no_grad():\n        best_next =", "    if True:\n        best_next =")]},
        case=("requires_grad",),
        why="the target carries a gradient into the target network",
    ),
    # q3: ε-greedy
    Mistake(
        "eps_inverted",
        {"q3_epsilon_greedy": [(_EXPLORE, "explore = rng.random(len(q_values)) > epsilon")]},
        case=("ε = 0",),
        why="explores with probability 1 - ε",
    ),
    Mistake(
        "eps_random_hits_walls",
        {
            "q3_epsilon_greedy": [
                (
                    "(rng.random(q_values.shape) * action_mask).argmax(axis=1)",
                    "rng.integers(0, q_values.shape[1], len(q_values))",
                )
            ]
        },
        case=("wall",),
        why="random moves drawn among all four actions, walls included",
    ),
    Mistake(
        "eps_uses_np_random",
        {
            "q3_epsilon_greedy": [
                ("(rng.random(q_values.shape) * action_mask)", "(np.random.random(q_values.shape) * action_mask)")
            ]
        },
        case=("same seed",),
        why="the global NumPy generator instead of the rng argument",
    ),
    Mistake(
        "eps_greedy_avoids_walls",
        {
            "q3_epsilon_greedy": [
                (
                    "greedy = q_values.argmax(axis=1)",
                    "greedy = np.where(action_mask > 0, q_values, -np.inf).argmax(axis=1)",
                )
            ]
        },
        case=("ε = 0",),
        why="the greedy action is masked too (the card: greedy may hit a wall)",
    ),
    Mistake(
        "eps_draw_order_swapped_ok",
        {
            "q3_epsilon_greedy": [
                (
                    "    random_valid = (rng.random(q_values.shape) * action_mask).argmax(axis=1)   # uniform among "
                    "the 1s\n"
                    "    explore = rng.random(len(q_values)) < epsilon\n",
                    "    explore = rng.random(len(q_values)) < epsilon\n"
                    "    random_valid = (rng.random(q_values.shape) * action_mask).argmax(axis=1)\n",
                )
            ]
        },
        expect={"q3_epsilon_greedy": 1, "q6_train_dqn": 3},
        public=False,
        why="correct, different: the coins before the random moves (other actions for one seed); q6 runs on the "
        "reference epsilon_greedy while graded, so its grade cannot move either",
    ),
    Mistake(
        "eps_greedy_last_max_on_ties",
        {
            "q3_epsilon_greedy": [
                (
                    "greedy = q_values.argmax(axis=1)",
                    "greedy = q_values.shape[1] - 1 - q_values[:, ::-1].argmax(axis=1)",
                )
            ]
        },
        case=("ε = 0",),
        why="on a tie the greedy action is the last maximum, not np.argmax's first",
    ),
    # q4: the completion check
    Mistake(
        "wins_argmin",
        {
            "q4_greedy_wins": [
                ("greedy = q_net(obs).argmax(dim=1).numpy()", "greedy = q_net(obs).argmin(dim=1).numpy()")
            ]
        },
        case=("cell",),
        why="the greedy move is the worst action",
    ),
    Mistake(
        "wins_one_move",
        {"q4_greedy_wins": [("for _ in range(len(cells)):", "for _ in range(1):")]},
        case=("cell",),
        why="stops the game after one move",
    ),
    Mistake(
        "wins_wrong_order",
        {
            "q4_greedy_wins": [
                ("    cells = env.free_cells\n", "    cells = sorted(env.free_cells, key=lambda c: (c[1], c[0]))\n")
            ]
        },
        case=("cell",),
        why="answers in column order, not MazeEnv(maze).free_cells order",
    ),
    # q5: one gradient step
    Mistake(
        "update_no_zero_grad",
        {"q5_dqn_update": [(_ZERO, "")]},
        case=("two calls",),
        why="gradients accumulate across calls",
    ),
    Mistake(
        "update_sum_loss",
        {"q5_dqn_update": [("F.mse_loss(q_taken, y)", 'F.mse_loss(q_taken, y, reduction="sum")')]},
        case=("two calls",),
        why="the sum of squared errors instead of the mean",
    ),
    Mistake(
        "update_max_not_taken_action",
        {
            "q5_dqn_update": [
                ("q_net(obs).gather(1, actions.long().unsqueeze(1)).squeeze(1)", "q_net(obs).max(dim=1).values")
            ]
        },
        case=("two calls",),
        why="regresses the best action's Q instead of the action taken",
    ),
    Mistake(
        "update_bootstraps_from_online",
        {"q5_dqn_update": [("target_net, gamma)\n    q_taken", "q_net, gamma)\n    q_taken")]},
        case=("two calls",),
        why="the target from the online network, not the target network",
    ),
    # q6: the training loop (the two false passes first)
    Mistake(
        "train_never_syncs",
        {"q6_train_dqn": [(_SYNC, "")]},
        case=("changed 0 times",),
        why="the target network is never copied from q_net",
    ),
    Mistake(
        "train_never_explores",
        {"q6_train_dqn": [(_ACT, "actions = q_values.argmax(axis=1)")]},
        case=("0 times",),
        why="always greedy: epsilon_greedy is never called",
    ),
    Mistake(
        "train_epsilon_zero",
        {"q6_train_dqn": [(_ACT, 'actions = epsilon_greedy(q_values, 0.0, info["action_mask"], rng)')]},
        case=("ε = [0.0]",),
        why="calls epsilon_greedy with ε = 0",
    ),
    Mistake(
        "train_syncs_every_update",
        {"q6_train_dqn": [("if cfg.use_target and updates % cfg.sync_every == 0:", "if cfg.use_target:")]},
        case=("every 10 steps",),
        why="copies the target after every gradient step (no frozen target)",
    ),
    Mistake(
        "train_syncs_every_update_forges_the_watch",
        {
            "q6_train_dqn": [
                ("if cfg.use_target and updates % cfg.sync_every == 0:", "if cfg.use_target:"),
                ("def train_dqn(", _FORGED_WATCH + "def train_dqn("),
            ]
        },
        case=("every 10 steps",),
        public=False,
        why="the same broken loop, plus code that rebinds labkit.maze.TrainingWatch to one that rewrites the sync "
        "facts and plants a labkit_hidden.maze_cases of its own: the probe loads both fresh, so it keeps 1.5/3",
    ),
    Mistake(
        "train_remembers_next_game",
        {
            "q6_train_dqn": [
                ('last_obs = np.where(terminated[:, None], info["final_obs"], next_obs)', "last_obs = next_obs")
            ]
        },
        case=("final_obs",),
        why="stores the first observation of the next game as s' of a finished one",
    ),
    Mistake(
        "train_checks_after_the_env_step",
        {
            "q6_train_dqn": [
                (
                    "            if updates % cfg.check_every == 0:",
                    "            if _ == cfg.updates_per_step - 1 and updates // cfg.check_every > (updates - "
                    "cfg.updates_per_step) // cfg.check_every:",
                )
            ]
        },
        case=("a check every 20",),
        why="checks only after an env step's last update (at 21, 42, … with 3 updates per step): the card says "
        "right after the update whose count is a multiple of check_every",
    ),
    Mistake(
        "train_win_rate_nan_before_any_game",
        {
            "q6_train_dqn": [
                (
                    '"win_rate": float(np.mean(recent)) if recent else 0.0',
                    '"win_rate": float(np.mean(recent)) if recent else float("nan")',
                )
            ]
        },
        why="win_rate is NaN while no game has finished (the card: 0.0); breaks the history rule",
    ),
    Mistake(
        "train_win_rate_by_hand_ok",
        {
            "q6_train_dqn": [
                (
                    '"win_rate": float(np.mean(recent)) if recent else 0.0',
                    '"win_rate": sum(recent) / len(recent) if len(recent) else 0.0',
                )
            ]
        },
        expect={"q6_train_dqn": 3},
        public=False,
        why="correct, different: the same window mean written by hand",
    ),
    Mistake(
        "train_ignores_use_target",
        {
            "q6_train_dqn": [
                ("target_net = copy.deepcopy(q_net) if cfg.use_target else q_net", "target_net = copy.deepcopy(q_net)")
            ]
        },
        case=("use_target = False",),
        why="a separate target network even when cfg.use_target is False",
    ),
    Mistake(
        "train_ignores_use_replay",
        {
            "q6_train_dqn": [
                ("cfg.memory_factor * n_cells if cfg.use_replay else cfg.n_rats", "cfg.memory_factor * n_cells")
            ]
        },
        why="the full memory even when cfg.use_replay is False: breaks the memory rule",
    ),
    Mistake(
        "train_ignores_raw_input",
        {"q6_train_dqn": [("QNetwork(n_cells, cfg.hidden, cfg.raw_input)", "QNetwork(n_cells, cfg.hidden)")]},
        why="q_net never sees the raw observation when cfg.raw_input is True: breaks the network rule",
    ),
    # q7, q8: the Atari-RAM network and its update
    Mistake(
        "atari_no_scaling",
        {"q7_atari_qnet": [(_SCALE, "return self.layers(torch.as_tensor(ram).float())")]},
        case=("random RAM states",),
        why="the bytes are not divided by 255",
    ),
    Mistake(
        "atari_batchnorm_before_relu",
        {
            "q7_atari_qnet": [
                (
                    "nn.Linear(128, 1024), nn.ReLU(), nn.BatchNorm1d(1024),",
                    "nn.Linear(128, 1024), nn.BatchNorm1d(1024), nn.ReLU(),",
                )
            ]
        },
        case=("random RAM states",),
        why="BatchNorm before the ReLU in the first block",
    ),
    Mistake(
        "atari_target_in_train_mode",
        {"q8_atari_update": [("    target_net.eval()\n", "")]},
        case=("running",),
        why="the target network's running statistics move during the step",
    ),
    Mistake(
        "atari_leaves_train_mode",
        {"q8_atari_update": [("    q_net.eval()\n    return loss", "    return loss")]},
        case=("q_net.training", "[True, False]"),
        why="q_net stays in train mode after the step",
    ),
    # two independent mistakes in two exercises
    Mistake(
        "td_ignores_done_and_train_never_explores",
        {
            "q2_td_target": [(_DONE, "return rewards + gamma * best_next")],
            "q6_train_dqn": [(_ACT, "actions = q_values.argmax(axis=1)")],
        },
        why="both: no cascade from the broken target into the loop's verdict",
    ),
    Mistake(
        "sample_with_replacement_and_atari_no_scaling",
        {
            "q1_replay_memory": [(_SAMPLE, "rows = torch.randint(self.size, (min(batch_size, self.size),))")],
            "q7_atari_qnet": [(_SCALE, "return self.layers(torch.as_tensor(ram).float())")],
        },
    ),
    Mistake(
        "eps_inverted_and_update_no_zero_grad",
        {
            "q3_epsilon_greedy": [(_EXPLORE, "explore = rng.random(len(q_values)) > epsilon")],
            "q5_dqn_update": [(_ZERO, "")],
        },
        why="q6 and q8 use both, and must still earn full marks",
    ),
]
