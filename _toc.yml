# Table of contents: https://jupyterbook.org/en/stable/structure/toc.html
format: jb-book
root: book/intro
parts:
  - caption: Foundations
    chapters:
      - file: book/concepts
      - file: book/reinforce
  - caption: Policy gradients with a critic
    chapters:
      - file: book/actor_critic
      - file: book/ppo
  - caption: Search and self-play
    chapters:
      - file: book/mcts
      - file: book/selfplay
  - caption: Reference
    chapters:
      - file: book/references
