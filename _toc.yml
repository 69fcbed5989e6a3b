# Table of contents: https://jupyterbook.org/en/stable/structure/toc.html
format: jb-book
root: book/intro
parts:
  - caption: Foundations
    chapters:
      - file: book/concepts
      - file: book/bandits
      - file: book/mdp
  - caption: Learning values from experience
    chapters:
      - file: book/mc_td
      - file: book/function_approximation
      - file: book/value_based
  - caption: Policy gradients
    chapters:
      - file: book/reinforce
      - file: book/actor_critic
      - file: book/ppo
      - file: book/offpolicy_actor_critic
  - caption: Search and self-play
    chapters:
      - file: book/mcts
      - file: book/selfplay
      - file: book/connect_four
  - caption: Reference
    chapters:
      - file: book/run
      - file: book/scaling
      - file: book/benchmarks
      - file: book/notation
      - file: book/glossary
      - file: book/api
      - file: book/references
