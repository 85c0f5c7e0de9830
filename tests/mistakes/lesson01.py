"""Classic mistakes of lesson 01 (L2 regularization), as small edits of the solution's exercise cells.

One mistake each (what students really write), plus three variants with two independent mistakes in
two exercises. ``case`` words are what the broken exercise's hidden-check message must name.
"""

from mistakes.spec import Mistake

LESSON = "01_l2_regularization"

PEN = "    return torch.as_tensor(lam, dtype=squares.dtype) * squares / (2 * m)"
GRAD = "        grads.append(lam_k / m * p)"
DECAY = "        new.append((1 - lr * lam_k / m) * p - lr * g)"
HELD = "        heldout = ((model(grid.x) > 0).float() == truth).float().mean(dim=1)"
NORM = "        norm = torch.sqrt(sum(w.pow(2).flatten(1).sum(dim=1) for w in model.weights))"

MISTAKES = [
    # q1: the penalty
    Mistake(
        "penalty_lambda_over_m",
        {"q1_l2_penalty": [(PEN, PEN.replace("(2 * m)", "m"))]},
        case=("model", "λ"),
        why="λ/m instead of λ/(2m): the factor ½ that the gradient's 2 cancels",
    ),
    Mistake(
        "penalty_sums_all_models",
        {
            "q1_l2_penalty": [
                (
                    "squares = sum(p.pow(2).flatten(1).sum(dim=1) for p in params)",
                    "squares = sum(p.pow(2).sum() for p in params)",
                )
            ]
        },
        case=("model",),
        why="one sum over every model's weights (the wrong axis): each model pays for all",
    ),
    Mistake(
        "penalty_sums_three_dimensions_only",
        {
            "q1_l2_penalty": [
                (
                    "squares = sum(p.pow(2).flatten(1).sum(dim=1) for p in params)",
                    "squares = sum(p.pow(2).sum(dim=(1, 2)) for p in params)",
                )
            ]
        },
        case=("dimensions",),
        why="a sum over dims (1, 2), right only for 3-D weight tensors (biases and other shapes left out)",
    ),
    Mistake(
        "penalty_mean_not_sum",
        {"q1_l2_penalty": [("p.pow(2).flatten(1).sum(dim=1)", "p.pow(2).flatten(1).mean(dim=1)")]},
        case=("model",),
        why="mean of the squares instead of their sum",
    ),
    Mistake(
        "penalty_detached",
        {"q1_l2_penalty": [(PEN, PEN.replace("squares / (2 * m)", "squares.detach() / (2 * m)"))]},
        case=("autograd",),
        why="detaches the value (as .item()/numpy would): autograd sees no penalty",
    ),
    # q2: its gradient
    Mistake(
        "grad_keeps_the_half",
        {"q2_l2_penalty_grad": [(GRAD, GRAD.replace("/ m", "/ (2 * m)"))]},
        case=("model", "λ"),
        why="differentiates λ/(2m)·θ² to λ/(2m)·θ: the 2 forgotten",
    ),
    Mistake(
        "grad_lambda_not_per_model",
        {
            "q2_l2_penalty_grad": [
                (
                    "torch.as_tensor(lam, dtype=p.dtype).reshape(-1, *[1] * (p.dim() - 1))",
                    "torch.as_tensor(lam, dtype=p.dtype).mean()",
                )
            ]
        },
        case=("model", "λ"),
        why="one averaged λ for all models instead of λ_k for model k",
    ),
    # q3: one decay step
    Mistake(
        "decay_reports_half",
        {"q3_decay_step": [(DECAY, DECAY.replace("lam_k / m", "lam_k / (2 * m)"))]},
        case=("model", "λ"),
        why="the seed report's slip: decay factor 1 − αλ/(2m)",
    ),
    Mistake(
        "decay_in_place",
        {"q3_decay_step": [(DECAY, "        new.append(p.mul_(1 - lr * lam_k / m).sub_(lr * g))")]},
        case=("model",),
        why="modifies params in place (p.mul_/p.sub_): the caller's θ is gone",
    ),
    Mistake(
        "decay_growth_sign",
        {"q3_decay_step": [(DECAY, DECAY.replace("(1 - lr", "(1 + lr"))]},
        case=("model", "λ"),
        why="wrong sign: the factor grows the weights",
    ),
    Mistake(
        "decay_shrinks_the_data_step",
        {"q3_decay_step": [(DECAY, "        new.append((1 - lr * lam_k / m) * (p - lr * g))")]},
        case=("model",),
        why="decays the data step too: (1 − αλ/m)(θ − α∂J_data)",
    ),
    # q4: the training loop
    Mistake(
        "train_m_is_batch_size",
        {
            "q4_train": [
                (
                    "cost = bce + l2_penalty(penalised, stack.lam, m)",
                    "cost = bce + l2_penalty(penalised, stack.lam, xb.shape[1])",
                )
            ]
        },
        case=("model", "epochs"),
        why="m = the mini-batch size instead of the number of training examples",
    ),
    Mistake(
        "train_no_zero_grad",
        {"q4_train": [("            opt.zero_grad()\n", "")]},
        case=("model", "epochs"),
        why="never zeroes the gradients: each step uses the sum of all earlier ones",
    ),
    Mistake(
        "train_records_data_cost",
        {"q4_train": [("costs[epoch] += cost.detach()", "costs[epoch] += bce.detach()")]},
        case=("epoch",),
        why="records the cross-entropy only, not the penalised cost the card asks for",
    ),
    Mistake(
        "train_sums_batches",
        {"q4_train": [("        costs[epoch] /= n_batches\n", "")]},
        case=("epoch",),
        why="records the sum of an epoch's mini-batch costs, not their mean",
    ),
    Mistake(
        "train_new_generator_each_epoch",
        {
            "q4_train": [
                ("    gen = torch.Generator().manual_seed(cfg.shuffle_seed)\n", ""),
                (
                    "        n_batches = 0\n",
                    "        n_batches = 0\n        gen = torch.Generator().manual_seed(cfg.shuffle_seed)\n",
                ),
            ]
        },
        case=("model", "generator"),
        why="re-creates the seeded generator every epoch: the same batches each epoch",
    ),
    Mistake(
        "train_ignores_optimizer",
        {"q4_train": [("opt = optimizer or torch.optim.Adam", "opt = torch.optim.Adam")]},
        case=("SGD",),
        why="always builds a new Adam, ignoring the optimizer passed in (section 7's AdamW)",
    ),
    Mistake(
        "train_penalises_everything",
        {"q4_train": [("penalised = model.penalised(cfg.include_biases)", "penalised = list(model.parameters())")]},
        case=("model", "include_biases"),
        why="penalises the biases whatever cfg.include_biases says",
    ),
    Mistake(
        "train_mean_of_costs",
        {"q4_train": [("cost.sum().backward()", "cost.mean().backward()")]},
        case=("SGD",),
        why="backward of the mean of the K costs: each model's gradient divided by K",
    ),
    # q5: the experiment
    Mistake(
        "heldout_on_training_set",
        {
            "q5_run_experiment": [
                (HELD, "        heldout = ((model(stack.x) > 0).float() == stack.y).float().mean(dim=1)")
            ]
        },
        case=("held-out", "grid"),
        why="'held-out' accuracy measured on the training set (named in issue 10)",
    ),
    Mistake(
        "accuracy_threshold_half_on_logits",
        {"q5_run_experiment": [(HELD, HELD.replace("> 0)", "> 0.5)"))]},
        case=("held-out", "grid"),
        why="thresholds the logit at 0.5 (a probability's threshold)",
    ),
    Mistake(
        "norm_includes_biases",
        {"q5_run_experiment": [(NORM, NORM.replace("model.weights", "model.parameters()"))]},
        case=("weight norm",),
        why="the weight norm counts the biases too",
    ),
    Mistake(
        "norm_squared",
        {"q5_run_experiment": [(NORM, "        norm = sum(w.pow(2).flatten(1).sum(dim=1) for w in model.weights)")]},
        case=("weight norm",),
        why="reports Σθ², the squared norm, without the square root",
    ),
    Mistake(
        "seed_per_model",
        {
            "q5_run_experiment": [
                (
                    "seeds = [cfg.init_seed + d for d in range(len(datasets)) for _ in cfg.lams]",
                    "seeds = [cfg.init_seed + k for k in range(len(datasets) * len(cfg.lams))]",
                )
            ]
        },
        case=("model", "initial"),
        why="one init seed per model: the λ of one dataset no longer start equal",
    ),
    Mistake(
        "results_transposed",
        {
            "q5_run_experiment": [
                (
                    '"heldout_accuracy": heldout.reshape(shape).numpy()',
                    '"heldout_accuracy": heldout.reshape(shape[::-1]).T.numpy()',
                ),
                (
                    '"train_accuracy": train_acc.reshape(shape).numpy()',
                    '"train_accuracy": train_acc.reshape(shape[::-1]).T.numpy()',
                ),
            ]
        },
        case=("model",),
        why="reshapes the results λ-major: rows are no longer datasets",
    ),
    # two independent mistakes in two exercises
    Mistake(
        "twice_penalty_and_heldout",
        {
            "q1_l2_penalty": [(PEN, PEN.replace("(2 * m)", "m"))],
            "q5_run_experiment": [
                (HELD, "        heldout = ((model(stack.x) > 0).float() == stack.y).float().mean(dim=1)")
            ],
        },
        case=("model",),
        why="λ/m in the penalty and held-out accuracy on the training set",
    ),
    Mistake(
        "twice_decay_and_zero_grad",
        {
            "q3_decay_step": [(DECAY, DECAY.replace("lam_k / m", "lam_k / (2 * m)"))],
            "q4_train": [("            opt.zero_grad()\n", "")],
        },
        case=("model",),
        why="the report's λ/2m decay and a loop that never zeroes gradients",
    ),
    Mistake(
        "twice_grad_and_norm",
        {
            "q2_l2_penalty_grad": [(GRAD, GRAD.replace("/ m", "/ (2 * m)"))],
            "q5_run_experiment": [(NORM, NORM.replace("model.weights", "model.parameters()"))],
        },
        case=("model",),
        why="the gradient's forgotten 2 and a weight norm that counts the biases",
    ),
]
