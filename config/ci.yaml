# Tiny settings for CI and the end-to-end test (profile `ci`): the whole DAG on real data
# in a few minutes. Loaded after config/config.yaml, so only overrides are listed.
training:
  seeds: [0]
  pretrain_epochs: 150
  finetune_epochs: 40
vaedmp:
  pretrain_epochs: 100
  finetune_epochs: 30
