"""The command encoder: token ids -> y_cmd in R^512 (embedding, 2 LSTMs, FC + ReLU).

As the paper: a trainable word embedding (D_E = 128) with ``<unk>``, words
replaced by ``<unk>`` with p = 0.1 in training, an LSTM of 256 units then one
of 512 (tanh cell output), an FC 512 + ReLU; y_cmd is the output at the last
valid token of each command.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

PAD_ID = 0  # cgnet.vocab.PAD_ID
UNK_ID = 1  # cgnet.vocab.UNK_ID


class CommandEncoder(nn.Module):
    """Token ids [C, L] (0-padded) and lengths [C] -> command features [C, out_dim]."""

    def __init__(self, vocab_size: int, embed_dim: int = 128,
                 lstm_dims: tuple[int, int] = (256, 512), out_dim: int = 512,
                 word_dropout: float = 0.1) -> None:
        super().__init__()
        if vocab_size < 3:
            raise ValueError(f"vocab_size counts <pad>, <unk> and the words; got {vocab_size}")
        self.vocab_size = vocab_size
        self.word_dropout = word_dropout
        self.embed = nn.Embedding(vocab_size, embed_dim, padding_idx=PAD_ID)
        self.lstm1 = nn.LSTM(embed_dim, lstm_dims[0], batch_first=True)
        self.lstm2 = nn.LSTM(lstm_dims[0], lstm_dims[1], batch_first=True)
        self.fc = nn.Sequential(nn.Linear(lstm_dims[1], out_dim), nn.ReLU(inplace=True))

    def forward(self, tokens: Tensor, lengths: Tensor) -> Tensor:
        """y_cmd [C, out_dim]. Ids >= ``vocab_size`` count as ``<unk>``; a length of 0 reads
        the first (padding) step, so an empty command still gets a feature."""
        tokens = torch.where(tokens >= self.vocab_size, torch.full_like(tokens, UNK_ID), tokens)
        if self.training and self.word_dropout > 0:
            drop = (torch.rand(tokens.shape, device=tokens.device) < self.word_dropout)
            tokens = torch.where(drop & (tokens != PAD_ID), torch.full_like(tokens, UNK_ID),
                                 tokens)
        h, _ = self.lstm1(self.embed(tokens))
        h, _ = self.lstm2(h)
        last = (lengths.to(tokens.device).clamp(min=1, max=tokens.shape[1]) - 1).long()
        y = h[torch.arange(h.shape[0], device=h.device), last]
        return self.fc(y)
