"""Notebook 04's concept questions and predictions."""

from __future__ import annotations

from her_lab.course.question import Question

QUESTIONS: dict[str, Question] = {
    "do_nothing_level": Question(
        prompt="A policy that does nothing (zero actions at every step) succeeds in about 5 % of FetchPickAndPlace's "
               "test episodes. What does a learning curve that sits at 0.05 say about the agent?",
        choices={
            "a": "It has learned about 5 % of the task: it succeeds on the easiest goals, the first step of a "
                 "curve that climbs from here.",
            "b": "It succeeds in the test episodes that start with the block already in the gripper, which "
                 "need only a move to the goal.",
            "c": "The test is broken: a policy that never moves the block should score exactly 0, so the "
                 "success check must be misreading the goal.",
            "d": "Nothing yet: about 5 % of goals are drawn within 5 cm of the block's start, so never "
                 "touching it scores that much.",
        },
        answer="d",
        why={
            "a": "Success is all or nothing per episode, and these 5 % need no skill at all: a policy that never moves "
                 "gets them.",
            "b": "Test episodes never start grasped: GraspedStart wraps the training envs only.",
            "c": "Goals are drawn at random near the block's start; some land inside the 5 cm radius around where it "
                 "rests, and those episodes succeed without any action.",
            "d": "Those goals count as reached from the first step. A curve at 0.05 is the floor of the task, not a "
                 "start on it; learning shows as a rise above it.",
        },
    ),
    "test_success_noise": Question(
        prompt="Each epoch's test_success is the share of 20 deterministic test episodes that end within 5 cm of "
               "their goal. Once the agent has learned, why does it still move by about 0.1 from one epoch to the "
               "next?",
        choices={
            "a": "Each test draws 20 new starts and goals: at a true rate of 0.9 the successes vary by about "
                 "√(20 × 0.9 × 0.1) = 1.3 episodes, each 0.05.",
            "b": "The test policy still explores: the Gaussian noise and the 20 % random actions used in "
                 "training change the outcome of each test episode.",
            "c": "The networks keep being updated during the test episodes, so the policy that finishes a test "
                 "is not the one that began it.",
            "d": "MuJoCo's contacts are not deterministic, so the same start, goal and actions can end an "
                 "episode differently from one run to the next.",
        },
        answer="a",
        why={
            "a": "Twenty episodes are a small sample: a move of one or two episodes, 0.05 or 0.1, is chance. "
                 "That is why benchmarks/RESULTS.md reads the mean of three consecutive tests, and why the final "
                 "agents are scored on 100 episodes.",
            "b": "Tests run the deterministic policy: no noise and no random actions.",
            "c": "Nothing is learned during a test; the networks change only in the updates between tests.",
            "d": "The same seed gives the same episodes: a recording replays exactly, and the evaluation cell above "
                 "is checked in CI to give the same number every time.",
        },
    ),
    "clip_lower_bound": Question(
        prompt="Every reward is -1 or 0, nothing terminates, and the critic's targets are clipped to "
               "[-1/(1 - γ), 0], which is [-50, 0] at γ = 0.98. Which return is -1/(1 - γ)?",
        choices={
            "a": "The return of an episode that reaches the goal only at its very last step, after 50 rewards "
                 "of -1.",
            "b": "The undiscounted sum of the 50 rewards of an episode that never succeeds: -50 because episodes "
                 "last 50 steps.",
            "c": "The return of never reaching the goal: a reward of -1 at every step for ever, "
                 "-(1 + γ + γ^2 + ...).",
            "d": "The value below which the agent treats a goal as out of reach and stops trying to reach it.",
        },
        answer="c",
        why={
            "a": "Fifty rewards of -1 are worth -(1 - 0.98^50)/(1 - 0.98) = -31.8 (your return_of_reaching with "
                 "n = 50), well inside the range.",
            "b": "That 1/(1 - 0.98) and the episode length are both 50 is a coincidence: at γ = 0.9 the bound is "
                 "-10 while episodes still last 50 steps. The bound comes from γ, not from T.",
            "c": "It is the limit of your return_of_reaching as n grows without end. Time limits are not terminal, so "
                 "a value sums the rewards for ever; no sequence of -1s and 0s sums to less, and a target below it "
                 "is an estimate gone wrong.",
            "d": "Nothing in DDPG reads a value that way. The bound is only the lowest return the rewards allow, and "
                 "the clip uses it to keep targets possible.",
        },
    ),
    "q_landscape": Question(
        prompt="Prediction. The next cell colours Q(s, μ(s, g), g) over a grid of goals g around the table, for "
               "the first state of episode 1: the block on the table, the gripper above it, the desired goal 37 cm "
               "up in the air. Where will Q be highest, and how does it fall off?",
        choices={
            "a": "Highest at the desired goal, close to 0 there: it is the goal this episode asks for",
            "b": "Highest at the block itself, close to 0; lower the farther the goal lies, and lower still upwards",
            "c": "About the same everywhere and close to -50: before it holds the block, the agent cannot tell easy "
                 "goals from hard ones",
            "d": "Highest around the gripper, wherever the block is",
        },
        answer="b",
        prediction=True,
        why={
            "b": "A goal where the block already lies is reached at once. Every other goal costs the steps it takes "
                 "to carry the block there, and a goal in the air costs the grip and the lift as well. Read the "
                 "printout's value at the desired goal as steps of -1 at γ = 0.98 (the exercise above), and "
                 "compare it with the step at which episode 1 first came within 5 cm of that goal (the "
                 "recording's printout).",
        },
    ),
    "air_goals_harder": Question(
        prompt="Why are the goals in the air harder to learn than the goals on the table?",
        choices={
            "a": "Goals in the air are scored with a tighter success radius than goals on the table, so near "
                 "misses count as failures more often.",
            "b": "Many of them lie near the top of the arm's workspace, out of its reach once the block is "
                 "held between its fingers.",
            "c": "The clip on the critic's targets cuts off the low values that these far goals need, so the "
                 "critic cannot rank the actions toward them.",
            "d": "They need a grip and a lift; until the agent lifts the block no achieved goal is in the air, "
                 "so hindsight has none to relabel with.",
        },
        answer="d",
        why={
            "a": "The reward is the same for every goal: 0 within 5 cm, -1 elsewhere.",
            "b": "The goals lie at most 45 cm above the table, within the arm's reach: the shipped agent reaches "
                 "them (episode 1 above).",
            "c": "The clip bounds every target by the range of possible returns, the same for every goal: it favours "
                 "no height.",
            "d": "A goal on the table is reached by pushing, which random actions do now and then. A goal in the air "
                 "needs a sequence random actions almost never produce, and hindsight can only relabel with places "
                 "the block has been.",
        },
    ),
    "grasped_starts_help": Question(
        prompt="Half of the training episodes start with the block already between the fingers. What does that give "
               "the learner?",
        choices={
            "a": "Stored steps with the block in the air, which `future` turns into goals in the air with "
                 "reward 0; without them the lift must first be found by chance.",
            "b": "A demonstration: the agent learns to imitate the grasp it starts from, as behaviour cloning "
                 "learns from an expert's states and actions.",
            "c": "Easier test episodes too: half of them start with the block held, so test success rises long "
                 "before the agent can grasp.",
            "d": "A denser reward: steps with the block held between the fingers earn a share of the reward, "
                 "which guides the agent toward the lift.",
        },
        answer="a",
        why={
            "a": "The counts above show it: with no grasped starts random behaviour never lifted the block, and no "
                 "strategy can relabel with a place the block has not been.",
            "b": "Only the start state is set. No demonstrator's action is stored or imitated: every action in the "
                 "buffer is the agent's own.",
            "c": "The test envs never get grasped starts: test success measures the task as the env defines it.",
            "d": "The reward is unchanged: -1 unless the block is within 5 cm of the goal.",
        },
    ),
    "targets_every_update": Question(
        prompt="Prediction. Figure 1.2 moves the target networks once per cycle, 5 % of the way to the online "
               "networks (polyak 0.95: 95 % of the old target is kept each cycle). her_lab's PickAndPlace preset "
               "makes the same move after each of the cycle's 40 updates (target_update_every=1), so only "
               "0.95^40 = 13 % of the old target is left after a cycle. Everything else is the recipe of the "
               "\"cycle-targets\" preset. How many env steps until the test success first averages 0.9 over three "
               "epochs, against cycle-targets on the same seeds?",
        choices={
            "a": "About as many: how often the targets move only affects how stable the critic is, and the critic "
                 "learns from the same data either way",
            "b": "Fewer: each update's targets already hold much of what the updates before it learned, so a "
                 "value earned at the goal travels back along the episode in fewer cycles",
            "c": "More: a target that moves after every update is one the critic keeps chasing, which is why DQN "
                 "holds its target network fixed for thousands of updates",
            "d": "Fewer, because the targets then equal the online networks, so the critic's targets carry no "
                 "stale values at all",
        },
        answer="b",
        prediction=True,
        why={
            "b": "The critic regresses on r + γ Q'(s', μ'(s')), and Q' is an average of the critic's past weights. "
                 "Moved once per cycle by 5 %, that average reaches about 20 cycles (800 updates) back; moved "
                 "after every update by 5 %, about 20 updates back: 40 times as fresh, though still an average, "
                 "not a copy. Values therefore travel back along the episodes in fewer cycles. The env steps per "
                 "epoch are fixed (8,000), and the extra soft updates cost little next to an update's matrix "
                 "products. Your table compares a few runs; benchmarks/RESULTS.md reports the same change on six "
                 "seeds and both recipes side by side in one sweep.",
        },
    ),
}
