"""Webhook delivery (Standard Webhooks): signing, the address guard, per-tenant secrets and
the delivery schedule."""
