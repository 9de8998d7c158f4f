"""fasttrack.models"""
